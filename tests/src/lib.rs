//! Cross-crate end-to-end tests of magnav live in `tests/tests/`; this library is empty.
