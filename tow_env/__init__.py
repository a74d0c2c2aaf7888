"""tow_env: vertical dynamics of a towbarless aircraft towing system (placeholder during bootstrap)."""
