"""Starting the companion: `zerotilt run` (one process) and `zerotilt sim` (SITL + companion)."""
