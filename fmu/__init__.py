"""fmu package of fomuav-link."""
