"""What a person reads of a plan or a sequence, for the CLI and the web console alike: the PNG plot of
a run or a plan (`plot.py`) and a sequence file's one-line description (`sequences.py`). Above
`motion` and `sequence`, below `runtime`, `web` and `cli` (tests/test_layers.py)."""
