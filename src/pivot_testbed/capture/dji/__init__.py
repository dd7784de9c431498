"""capture/dji."""
