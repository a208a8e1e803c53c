// placeholder so the stage library has a source until the stage is written.
namespace smoe {}
