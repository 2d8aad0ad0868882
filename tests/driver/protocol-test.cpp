#include <gtest/gtest.h>

#include "driver/action-parser.h"
#include "driver/streamvln-prompt.h"

namespace edgevln::driver {

TEST(ActionParser, StreamVlnRule) {
  using A = Action;
  EXPECT_EQ(parse_actions("<|im_start|>assistant\n↑↑←→<|im_end|>"),
            (std::vector<A>{A::Forward, A::Forward, A::TurnLeft, A::TurnRight}));
  EXPECT_EQ(parse_actions("STOP"), std::vector<A>{A::Stop});
  EXPECT_EQ(parse_actions("↑STOP↑"), (std::vector<A>{A::Forward, A::Stop, A::Forward}));
  EXPECT_EQ(parse_actions("nothing here"), std::vector<A>{A::Stop});
  EXPECT_EQ(parse_actions(""), std::vector<A>{A::Stop});
  EXPECT_EQ(parse_actions("STO↑P"), std::vector<A>{A::Forward});
}

namespace {
std::string texts(const std::vector<Segment>& segments) {
  std::string out;
  for (const auto& s : segments)
    out += s.is_text() ? s.text : "<" + std::to_string(s.embeddings.size()) + ">";
  return out;
}
}  // namespace

TEST(StreamVlnPrompt, FirstTurnWithoutMemory) {
  const auto segments = first_turn("Walk to the sofa.", {}, std::vector<float>(6), true);
  EXPECT_EQ(
      texts(segments),
      "<|im_start|>system\nYou are a helpful assistant.<|im_end|>\n<|im_start|>user\nYou are "
      "an autonomous navigation assistant. Your task is to Walk to the sofa. Devise an action "
      "sequence to follow the instruction using the four actions: TURN LEFT (←) or TURN RIGHT "
      "(→) by 15 degrees, MOVE FORWARD (↑) by 25 centimeters, or STOP. you can see <6>."
      "<|im_end|>\n<|im_start|>assistant\n<|im_end|>\n");
  EXPECT_TRUE(segments[1].tap);
}

TEST(StreamVlnPrompt, FirstTurnWithMemoryAndLaterTurn) {
  const auto segments = first_turn("Go.", {std::vector<float>(2), std::vector<float>(3)},
                                   std::vector<float>(4), false);
  const std::string text = texts(segments);
  EXPECT_NE(text.find("or STOP. These are your historical observations <5>. you can see <4>."),
            std::string::npos)
      << text;
  // No newline before the next user turn: the previous <|im_end|> is followed directly.
  EXPECT_EQ(texts(later_turn(std::vector<float>(4), false, "there is ")),
            "<|im_start|>user\nthere is <4>.<|im_end|>\n<|im_start|>assistant\n<|im_end|>\n");
  EXPECT_EQ(streamvln_image_phrases().size(), 7u);
}

}  // namespace edgevln::driver
