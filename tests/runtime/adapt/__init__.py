"""Tests of few-shot adaptation and its validation gate (runtime/adapt/)."""
