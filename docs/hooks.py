"""mkdocs hooks: pages generated from the code so that they cannot drift (filled in below)."""
