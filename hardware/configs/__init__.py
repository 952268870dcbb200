"""Radar configuration files of recordings the project ships support for (TI .cfg, read by hardware.ticfg)."""
