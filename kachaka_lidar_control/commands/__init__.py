"""Subcommands of the `kachaka-lidar` command line (one module per name in cli.COMMANDS)."""
