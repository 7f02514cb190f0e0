"""Physics without I/O or exudyn: the modeling solution (Eqs 1-7), parameter records, model topology, the hand-assembled linear model, modal identification, element geometry."""
