"""Flying a scenario: in one process, or over MAVLink with a bridge and one agent process per aircraft."""
