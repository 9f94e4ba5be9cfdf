"""auv_sim node package."""
