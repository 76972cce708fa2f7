"""student_station."""
