"""pmp_shoot test suite."""
