// placeholder: replaced by the capture implementation.
#include "smoe/capture/capture.h"
