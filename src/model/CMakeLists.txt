# hivt::model — see docs/architecture.md for what this library owns.
