"""gyrocalc: read-out electronics requirements for wave gyroscopes."""
