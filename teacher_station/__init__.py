"""teacher_station."""
