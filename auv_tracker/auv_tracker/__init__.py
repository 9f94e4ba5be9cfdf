"""auv_tracker node package."""
