# clang-tidy configuration (make static-analysis). Every check family is on; the waivers below
# are the only ones, each with its reason. Warnings are errors.
Checks: >
  -*,
  bugprone-*,
  cert-*,
  clang-analyzer-*,
  misc-*,
  performance-*,
  portability-*,
  readability-misleading-indentation,
  readability-redundant-declaration,
  readability-non-const-parameter,
  -bugprone-easily-swappable-parameters,
  -clang-analyzer-security.insecureAPI.DeprecatedOrUnsafeBufferHandling,
  -cert-err33-c,
  -bugprone-reserved-identifier,
  -cert-dcl37-c,
  -cert-dcl51-cpp,
  -misc-unused-parameters
# Waivers:
#  bugprone-easily-swappable-parameters: the physics API takes several reals of one type by
#    design (angles, rates); names and units document the order, the tests fix it.
#  clang-analyzer-security.insecureAPI.DeprecatedOrUnsafeBufferHandling: flags every memcpy and
#    memset as "use memcpy_s" (Annex K), which C11 toolchains here (glibc, newlib) do not provide.
#  cert-err33-c: unchecked printf/fprintf results in the host tools (the replay tool's output
#    errors show up as a short file; stdout write errors are checked once at exit).
#  bugprone-reserved-identifier, cert-dcl37-c, cert-dcl51-cpp: the MCU startup code must define
#    the toolchain's reserved names (_init, _fini, _sidata, ...).
#  misc-unused-parameters: HAL ports keep the contract's parameters they do not need.
WarningsAsErrors: '*'
HeaderFilterRegex: '(firmware|hal|tools)/.*'
