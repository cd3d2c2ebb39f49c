"""docs/reproduction.md, generated: the article's claims measured on the offline runner."""
