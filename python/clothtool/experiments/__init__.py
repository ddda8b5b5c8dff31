"""Experiments on clothtool datasets, each runnable as ``python -m clothtool.experiments.<name>``.

- :mod:`clothtool.experiments.table2`: the paper's Table II protocol (random forest on dGLI,
  normalised border and border image features; frame splits and splits by demonstration).
"""
