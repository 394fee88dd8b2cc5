//! The contingency study program: pipeline, session and command-line tools.
