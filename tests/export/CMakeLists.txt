# Tests of the machine-config emitter.
