"""controllers package of fomuav-link."""
