"""auv_planner node package."""
