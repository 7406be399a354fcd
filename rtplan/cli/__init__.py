"""The ``rtplan`` command line: one thin module per subcommand."""
