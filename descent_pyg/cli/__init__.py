"""The ``descent`` command line: one module per subcommand, registered in :mod:`descent_pyg.cli.main`."""
