"""The teacher side of P2's dough rolling: the teacher robot as a haptic device (P2 (5) and the
device output of shared control) and the scripted operator who demonstrates and corrects."""
