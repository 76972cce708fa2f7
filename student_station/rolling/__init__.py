"""The student's rolling capability (P2): stages, control, and the arm that runs them."""
