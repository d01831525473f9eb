"""Command-line layer: parses options, calls library functions, prints or writes results."""
