"""The small runtime every service shares: bus config, codec, node base, dispatcher, Zenoh adapter."""
