// A translation unit with the public header and nothing else (ctest PublicHeaders.CompileAloneAsCxx17);
// twice, for the include guard.
#include <crowdskin/crowdskin.h>
#include <crowdskin/crowdskin.h>
