"""sitl package of fomuav-link."""
