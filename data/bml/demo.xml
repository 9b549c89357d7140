<?xml version="1.0" encoding="UTF-8"?>
<!-- The gestus demo: a greeting, then a short co-speech explanation with beats,
     deictics and iconics of contrasting expressivity, and head nods and shakes. -->
<bml xmlns="http://www.bml-initiative.org/bml/bml-1.0" id="intro" characterId="agent">
  <speech id="s1">
    <text><sync id="hello"/>Hello there! <sync id="me"/>I am gestus, and I move <sync id="you"/>for you.</text>
  </speech>
  <gesture id="wave" lexeme="WAVE" mode="RIGHT_HAND" start="s1:hello" repetition="2"/>
  <head id="nod1" lexeme="NOD" start="s1:hello+0.3" amount="0.8"/>
  <gesture id="self" lexeme="POINT_SELF" start="s1:me"/>
  <gesture id="offer" lexeme="POINT_YOU" start="s1:you"/>
</bml>
<bml xmlns="http://www.bml-initiative.org/bml/bml-1.0" id="explain" characterId="agent" composition="APPEND">
  <speech id="s2">
    <text><sync id="big"/>Some ideas are big, <sync id="small"/>others are small, <sync id="beat1"/>but every one <sync id="beat2"/>matters.</text>
  </speech>
  <gesture id="big" lexeme="BIG" start="s2:big">
    <description priority="1" type="gretabml">
      <SPC.value>0.8</SPC.value><PWR.value>0.6</PWR.value><FLD.value>0.5</FLD.value>
    </description>
  </gesture>
  <gesture id="small" lexeme="SMALL" start="s2:small">
    <description priority="1" type="gretabml">
      <SPC.value>-0.6</SPC.value><PWR.value>-0.5</PWR.value><TMP.value>-0.4</TMP.value>
    </description>
  </gesture>
  <gesture id="b1" lexeme="BEAT" mode="RIGHT_HAND" start="s2:beat1"/>
  <gesture id="b2" lexeme="BEAT" mode="RIGHT_HAND" start="s2:beat2">
    <description priority="1" type="gretabml">
      <PWR.value>0.9</PWR.value><TMP.value>0.5</TMP.value>
    </description>
  </gesture>
  <head id="shake" lexeme="SHAKE" start="s2:small" repetition="2"/>
  <head id="nod2" lexeme="NOD" stroke="b2:stroke" amount="1.0"/>
</bml>
