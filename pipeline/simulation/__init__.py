"""The exudyn drive-by: model build and modes, solver loop, recorder. The only package that imports exudyn."""
