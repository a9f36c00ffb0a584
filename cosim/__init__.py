"""cosim: FMU co-simulation workbench for magnetic-bearing and maglev control studies."""

__version__ = "0.1.0"
