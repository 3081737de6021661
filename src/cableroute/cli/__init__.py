"""Command-line interface: ``cableroute <command>``; one thin module per command."""
