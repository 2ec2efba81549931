"""The scenarios shipped with formation, as TOML files; ``formation run NAME`` finds them by name."""
