"""Tests of app/serving/, mirroring the source tree."""
