#include "flgrip/report/html.hpp"

#include <cmark-gfm-core-extensions.h>
#include <cmark-gfm.h>

#include <fstream>
#include <iterator>
#include <memory>
#include <mutex>

namespace flgrip::report {
namespace {

std::string base64(const std::string& bytes) {
  static constexpr char kAlphabet[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const unsigned v = (static_cast<unsigned char>(bytes[i]) << 16) | (static_cast<unsigned char>(bytes[i + 1]) << 8) |
                       static_cast<unsigned char>(bytes[i + 2]);
    for (int s = 18; s >= 0; s -= 6) out += kAlphabet[(v >> s) & 63];
  }
  if (i < bytes.size()) {
    const bool two = i + 1 < bytes.size();
    const unsigned v = (static_cast<unsigned char>(bytes[i]) << 16) | (two ? static_cast<unsigned char>(bytes[i + 1]) << 8 : 0);
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += two ? kAlphabet[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

std::string escape(const std::string& text) {
  std::string out;
  for (char c : text) out += c == '<' ? "&lt;" : c == '>' ? "&gt;" : c == '&' ? "&amp;" : std::string(1, c);
  return out;
}

std::string render(const std::string& markdown) {
  static std::once_flag registered;
  std::call_once(registered, [] { cmark_gfm_core_extensions_ensure_registered(); });
  const std::unique_ptr<cmark_parser, decltype(&cmark_parser_free)> parser(cmark_parser_new(CMARK_OPT_DEFAULT),
                                                                           cmark_parser_free);
  if (cmark_syntax_extension* table = cmark_find_syntax_extension("table"))
    cmark_parser_attach_syntax_extension(parser.get(), table);
  cmark_parser_feed(parser.get(), markdown.data(), markdown.size());
  const std::unique_ptr<cmark_node, decltype(&cmark_node_free)> document(cmark_parser_finish(parser.get()),
                                                                         cmark_node_free);
  char* html = cmark_render_html(document.get(), CMARK_OPT_DEFAULT, cmark_parser_get_syntax_extensions(parser.get()));
  std::string out(html);
  std::free(html);
  return out;
}

}  // namespace

std::string html_report(const std::string& markdown, const std::string& title, const OutputDir& dir) {
  std::string body = render(markdown);
  // Embed <img src="NAME.png"> from the output directory.
  for (std::size_t pos = body.find("src=\""); pos != std::string::npos; pos = body.find("src=\"", pos + 5)) {
    const std::size_t start = pos + 5, end = body.find('"', start);
    if (end == std::string::npos) break;
    const std::string name = body.substr(start, end - start);
    if (name.size() < 4 || name.compare(name.size() - 4, 4, ".png") != 0 || name.find('/') != std::string::npos) continue;
    std::ifstream in(dir.path(name), std::ios::binary);
    if (!in) continue;
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const std::string uri = "data:image/png;base64," + base64(bytes);
    body.replace(start, end - start, uri);
    pos = start + uri.size();
  }
  return "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>" + escape(title) +
         "</title>\n<style>\nbody { font-family: sans-serif; max-width: 60em; margin: 2em auto; padding: 0 1em; "
         "line-height: 1.45; color: #222; }\ntable { border-collapse: collapse; margin: 1em 0; font-size: 0.92em; }\n"
         "th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: right; }\n"
         "th:first-child, td:first-child { text-align: left; }\nimg { max-width: 100%; }\n"
         "code { background: #f3f3f3; padding: 0 0.2em; }\n</style>\n</head>\n<body>\n" +
         body + "</body>\n</html>\n";
}

void write_reports(const OutputDir& dir, const std::string& markdown, const std::string& title) {
  dir.write("report.md", markdown);
  dir.write("report.html", html_report(markdown, title, dir));
}

}  // namespace flgrip::report
