"""Test helpers for the fuzzy-neural networks."""

from __future__ import annotations

from fnn.frequency_response import pitch_response  # noqa: F401  (the tests' measurement)


def torch_net(group, k):
    """The torch ``fnn.anfis.Anfis`` holding network ``k`` of a numpy group."""
    import torch

    from fnn.anfis import Anfis, AnfisSpec

    n_mfs = group.centres.shape[2]
    spec = AnfisSpec(input_ranges=((-1.0, 1.0),) * 3, n_mfs=n_mfs,
                     output_range=tuple(group.output_range[k]),
                     rules=tuple(map(tuple, group.rule_index)))
    net = Anfis(spec)
    with torch.no_grad():
        net.centres.copy_(torch.tensor(group.centres[k]))
        net.sigmas.copy_(torch.tensor(group.sigmas[k]))
        net.consequents.copy_(torch.tensor(group.consequents[k]))
    return net
