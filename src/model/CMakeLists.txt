# hivt::model: HiVT in libtorch (filled in by the model work in progress).
