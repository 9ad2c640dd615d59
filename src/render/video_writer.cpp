#include "toonfem/render/video_writer.hpp"

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/imgutils.h>
#include <libavutil/opt.h>
#include <libswscale/swscale.h>
}

#include <filesystem>

#include "toonfem/io/atomic_file.hpp"
#include "toonfem/io/interrupt.hpp"

namespace toonfem::render {
namespace {
/// libav's words for an error code ("No space left on device").
std::string av_error(int code) {
  char text[AV_ERROR_MAX_STRING_SIZE] = {};
  av_strerror(code, text, sizeof text);
  return text;
}
}  // namespace

struct VideoWriter::Av {
  AVFormatContext* format = nullptr;
  AVCodecContext* codec = nullptr;
  AVStream* stream = nullptr;
  AVFrame* frame = nullptr;
  AVPacket* packet = nullptr;
  SwsContext* sws = nullptr;
  int width = 0, height = 0;
  ~Av() {
    sws_freeContext(sws);
    av_packet_free(&packet);
    av_frame_free(&frame);
    avcodec_free_context(&codec);
    if (format) {
      if (format->pb) avio_closep(&format->pb);
      avformat_free_context(format);
    }
  }
  Status drain() {
    for (;;) {
      const int r = avcodec_receive_packet(codec, packet);
      if (r == AVERROR(EAGAIN) || r == AVERROR_EOF) return Ok{};
      if (r < 0) return Error{"video encoding failed: " + av_error(r)};
      av_packet_rescale_ts(packet, codec->time_base, stream->time_base);
      packet->stream_index = stream->index;
      if (const int w = av_interleaved_write_frame(format, packet); w < 0) return Error{"cannot write the video: " + av_error(w)};
    }
  }
};

Result<std::unique_ptr<VideoWriter>> VideoWriter::open(const std::string& path, int width, int height, int fps) {
  if (width < 16 || height < 16) return Error{"video frames must be at least 16 × 16", path};
  if (fps < 1 || fps > 1000) return Error{"frame rate must be between 1 and 1000", path};
  av_log_set_level(AV_LOG_ERROR);  // the encoder's statistics are not the user's business
  std::unique_ptr<VideoWriter> w(new VideoWriter());
  w->path_ = path;
  w->tmp_ = io::temp_path(path);
  w->av_ = std::make_unique<Av>();
  Av& av = *w->av_;
  av.width = width & ~1;
  av.height = height & ~1;
  if (avformat_alloc_output_context2(&av.format, nullptr, "mp4", w->tmp_.c_str()) < 0 || !av.format)
    return Error{"libavformat has no MP4 muxer", path};
  const AVCodec* codec = avcodec_find_encoder_by_name("libx264");
  if (!codec) codec = avcodec_find_encoder(AV_CODEC_ID_H264);
  if (!codec) codec = avcodec_find_encoder(AV_CODEC_ID_MPEG4);
  if (!codec) return Error{"libavcodec has neither an H.264 nor an MPEG-4 encoder", path};
  w->codec_ = codec->name;
  av.stream = avformat_new_stream(av.format, nullptr);
  av.codec = avcodec_alloc_context3(codec);
  av.codec->width = av.width;
  av.codec->height = av.height;
  av.codec->time_base = AVRational{1, fps};
  av.codec->framerate = AVRational{fps, 1};
  av.codec->pix_fmt = AV_PIX_FMT_YUV420P;
  av.codec->gop_size = 2 * fps;
  av.codec->max_b_frames = 2;
  av.codec->thread_count = 1;  // reproducible, and the simulation owns the cores
  if (codec->id == AV_CODEC_ID_H264) {
    av_opt_set(av.codec->priv_data, "preset", "veryfast", 0);
    av_opt_set(av.codec->priv_data, "crf", "20", 0);
  } else {
    av.codec->bit_rate = 8'000'000;
  }
  if (av.format->oformat->flags & AVFMT_GLOBALHEADER) av.codec->flags |= AV_CODEC_FLAG_GLOBAL_HEADER;
  if (avcodec_open2(av.codec, codec, nullptr) < 0) return Error{"cannot open the " + w->codec_ + " encoder", path};
  avcodec_parameters_from_context(av.stream->codecpar, av.codec);
  av.stream->time_base = av.codec->time_base;
  if (const int r = avio_open(&av.format->pb, w->tmp_.c_str(), AVIO_FLAG_WRITE); r < 0)
    return Error{"cannot write: " + av_error(r), path};
  if (avformat_write_header(av.format, nullptr) < 0) return Error{"cannot write the MP4 header", path};
  av.frame = av_frame_alloc();
  av.frame->format = AV_PIX_FMT_YUV420P;
  av.frame->width = av.width;
  av.frame->height = av.height;
  if (av_frame_get_buffer(av.frame, 0) < 0) return Error{"out of memory for video frames", path};
  av.packet = av_packet_alloc();
  av.sws = sws_getContext(width, height, AV_PIX_FMT_RGBA, av.width, av.height, AV_PIX_FMT_YUV420P, SWS_BILINEAR, nullptr,
                          nullptr, nullptr);
  if (!av.sws) return Error{"cannot convert RGBA to YUV", path};
  return w;
}

VideoWriter::~VideoWriter() {
  if (!closed_) {
    av_.reset();
    std::error_code ec;
    std::filesystem::remove(tmp_, ec);  // an unfinished video is not left behind
  }
}

Status VideoWriter::add(const Image& image) {
  if (io::interrupted()) return io::interrupted_error();
  Av& av = *av_;
  if (av_frame_make_writable(av.frame) < 0) return Error{"video frame not writable", path_};
  const uint8_t* src[1] = {image.rgba.data()};
  const int stride[1] = {4 * image.width};
  sws_scale(av.sws, src, stride, 0, image.height, av.frame->data, av.frame->linesize);
  av.frame->pts = frames_++;
  if (avcodec_send_frame(av.codec, av.frame) < 0) return Error{"video encoding failed", path_};
  return av.drain();
}

Status VideoWriter::close() {
  if (closed_) return Ok{};
  Av& av = *av_;
  avcodec_send_frame(av.codec, nullptr);
  if (auto s = av.drain(); !s) return s.take_error().in_file(path_);
  if (const int r = av_write_trailer(av.format); r < 0) return Error{"cannot finish the MP4: " + av_error(r), path_};
  if (const int r = avio_closep(&av.format->pb); r < 0) return Error{"cannot finish the MP4: " + av_error(r), path_};
  av_.reset();
  // A run stopped now keeps no video: the destructor removes the temporary.
  if (io::interrupted()) return io::interrupted_error();
  std::error_code ec;
  std::filesystem::rename(tmp_, path_, ec);
  if (ec) return Error{"cannot move the finished video into place: " + ec.message(), path_};
  closed_ = true;
  return Ok{};
}

}  // namespace toonfem::render
