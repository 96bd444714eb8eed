"""The gains.json file format: its constants and keys, its strict reader and its atomic writer."""
