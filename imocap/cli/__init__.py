"""The ``imocap`` command: :mod:`.main` and one module per subcommand group."""
