#!/bin/sh
# Builds the CVODE comparator against Debian's libsundials-dev
# (apt-get install libsundials-dev) into target/stiff_cvode.
set -e
cd "$(dirname "$0")/../.."
mkdir -p target
cc -O2 -o target/stiff_cvode peers/cvode/stiff_cvode.c \
  -lsundials_cvode -lsundials_nvecserial -lsundials_sunlinsoldense -lsundials_sunmatrixdense -lsundials_generic -lm
