#!/usr/bin/env bash
# An hour's run (issue 29): the reproduction on the 1 kHz wall clock for 60 minutes, its
# scene repeating its episode, recording, with a live Foxglove client attached and
# reading throughout; each minute the process's RSS and the run's late ticks and
# overruns (`supple run --summary-every 60`). It is the CI test
# `a_long_run_keeps_its_memory_flat_its_recording_whole_and_its_live_client_served`
# (60 s, a sample every 10 s) run for longer, so both hold the same bounds: RSS after
# the first minute within 16 MiB of it, a summary every minute, the recording whole to
# within a second of the end, the client served to the end.
#
#   scripts/hour.sh [MINUTES]     (default 60)
#
# Prints each minute's RSS and summary at the end (BENCHMARKS.md, "An hour").
set -euo pipefail
cd "$(dirname "$0")/.."
minutes=${1:-60}
SUPPLE_SOAK_S=$((minutes * 60)) SUPPLE_SOAK_SAMPLE_S=60 \
    cargo test --all-features --locked --test live -- --nocapture --exact \
    a_long_run_keeps_its_memory_flat_its_recording_whole_and_its_live_client_served
