"""What the project computes from gaits and runs: inverse dynamics, metrics, stability, figures,
videos and the reproduction report."""
