"""The paper's studies (Jung et al. 2014): its cases and Table 1 beside its numbers (`reproduce`), the
measurements behind each miss (`diagnosis`), and the ablation of the adaptive band (`ablation`,
`ablation_report`). `bdob-gym reproduce` runs them and writes ``docs/reproduction/``."""
