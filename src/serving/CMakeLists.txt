# hivt::serving — see docs/architecture.md for what this library owns.
