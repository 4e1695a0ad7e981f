# hivt::scene — see docs/architecture.md for what this library owns.
