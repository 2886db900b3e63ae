"""A flight's records: the run directory (``rundir``), the loop's column recorder
(``columns``), the metrics over a flight log (``metrics``), its plots (``plots``) and the
Markdown report over run directories (``report``)."""
