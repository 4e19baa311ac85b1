"""Sub-commands of ``kachaka-lidar``: one module each, with ``add_parser(subparsers)``."""
