"""{{name}}: a Motorlab project."""
