"""Paper Sections III-B and III-C: track classification, clustering and GP activity learning."""
