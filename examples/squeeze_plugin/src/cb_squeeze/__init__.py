"""cb_squeeze: a third-party controlbasis distribution (see plugin.py for what it contributes)."""
