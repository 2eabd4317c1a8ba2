"""The one sensor/motor API that controllers and SAGA use; backends: sim (wraps model)."""
