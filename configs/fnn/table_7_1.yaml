# Table 7-1 of the seed: fuzzy rule matrix for the neural network's weight adjustment.
#
# Inputs: the error e (normalised to (-1, +1), the table's columns) and the error rate ė
# (normalised to (-3, +3), the table's rows); output: the size of the weight adjustment.
# The seed printed the matrix as an image; it keeps one cell in its text (section 7.4):
#   "From the second column and last row, if the error is BN and the error rate is BP then
#    the adjustment should be M."
# The second column (the first holds the row labels) is e = BN and the last row is ė = BP, so
# rows are ė from BN (top) to BP (bottom) and columns are e from BN (left) to BP (right).
# That cell is listed under seed_cells and the loader refuses a table that contradicts it.
#
# The other 48 cells are designed (they are not the seed's), from these rules of thumb:
#  1. Adjust more while the error is large: for a fixed error rate, the adjustment does not
#     decrease as |e| grows along the direction the error is moving.
#  2. Adjust more while the error is growing (e and ė of the same sign, or e = ZO with any
#     ė != ZO: it is leaving zero) and less while it is shrinking (opposite signs: the error is
#     already correcting itself, and a large adjustment would overshoot).  For a fixed e, the
#     adjustment does not decrease as ė moves in e's direction.
#  3. Symmetric in sign: (e, ė) and (-e, -ė) get the same adjustment (the table is an
#     adjustment *size*; the sign comes from the error itself).
#  4. Nothing to do at rest: e = ZO, ė = ZO gives VVS; the largest (VVB) is reserved for a
#     big error that is still growing fast.
#  5. The seed's cell: a big error already closing fast (BN, BP) gets M, a middle value.
# Numerically, with term indices i (e) and j (ė) in -3..3 and the "growth" g = j*sign(i)
# (g = |j| when i = 0), the cells were written as VVS..VVB[clip(floor(1.5|i| + 0.5 g + 0.5))];
# tests/test_rules.py checks the properties above directly, not this formula.
name: table_7_1_weight_adjustment
inputs: [e, e_dot]
e_universe: [-1.0, 1.0]
e_dot_universe: [-3.0, 3.0]
output_universe: [0.0, 1.0]
terms_in: [BN, MN, SN, ZO, SP, MP, BP]
terms_out: [VVS, VS, S, M, B, VB, VVB]
rows: e_dot        # each row is one e_dot term, in terms_in order
columns: e         # each entry of a row is one e term, in terms_in order
table:
  #     e:  BN   MN   SN   ZO   SP   MP   BP
  BN: [VVB,  VB,   M,   S, VVS,   S,   M]
  MN: [VVB,   B,   M,  VS,  VS,   S,   B]
  SN: [ VB,   B,   S,  VS,  VS,   M,   B]
  ZO: [ VB,   M,   S, VVS,   S,   M,  VB]
  SP: [  B,   M,  VS,  VS,   S,   B,  VB]
  MP: [  B,   S,  VS,  VS,   M,   B, VVB]
  BP: [  M,   S, VVS,   S,   M,  VB, VVB]
seed_cells:
  - {e: BN, e_dot: BP, out: M}
