"""The reflex spec grammar (reflex.lark), shipped inside the wheel as reflexc.grammars."""
