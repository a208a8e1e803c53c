// placeholder: replaced by the image I/O implementation.
#include "smoe/io/image.h"
